//! Scratch: drive an Instance with a sine and print the force.
use eulerbush::fmi2::instance::{Instance, Status};
fn main() {
    let deriv = std::env::args().nth(1).map(|a| a == "d").unwrap_or(false);
    let h: f64 = std::env::args()
        .nth(2)
        .map(|a| a.parse().unwrap())
        .unwrap_or(1e-5);
    let mut i = Instance::new("x", None, false).unwrap();
    assert_eq!(i.set_integer(&[0], &[32]), Status::Ok);
    assert_eq!(i.enter_initialization(), Status::Ok);
    assert_eq!(i.exit_initialization(), Status::Ok);
    let (a, w) = (1e-4, 2.0 * std::f64::consts::PI * 200.0);
    let n = (0.01 / h).round() as usize;
    for k in 0..n {
        let t = k as f64 * h;
        i.set_real(&[0], &[a * (w * t).sin()]);
        if deriv {
            i.set_input_derivatives(
                &[0, 0],
                &[1, 2],
                &[a * w * (w * t).cos(), -a * w * w * (w * t).sin()],
            );
        }
        let s = i.do_step(t, h);
        assert_eq!(s, Status::Ok, "{:?}", i.log);
        let mut f = [0.0];
        i.get_real(&[2], &mut f);
        if (k + 1) % (n / 16) == 0 {
            println!(
                "{:.5} x {:+.4e} F {:+.4e}",
                t + h,
                a * (w * (t + h)).sin(),
                f[0]
            );
        }
    }
}
