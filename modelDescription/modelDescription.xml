<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="EulerBush" guid="{7f3b2c9e-4a1d-4e58-9b6f-eb2f0a1c5d02}" description="Rubber/hydro bush, full-Eulerian fixed-mesh FSI: shaft displacement in, bush reaction force out. Default scene: annulus-elastic" generationTool="EulerBush 0.1.0" version="0.1.0" variableNamingConvention="structured" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="EulerBush" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="true" maxOutputDerivativeOrder="1" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="true"/>
  <UnitDefinitions>
    <Unit name="m">
      <BaseUnit m="1"/>
    </Unit>
    <Unit name="N">
      <BaseUnit kg="1" m="1" s="-2"/>
    </Unit>
    <Unit name="s">
      <BaseUnit s="1"/>
    </Unit>
    <Unit name="1/s">
      <BaseUnit s="-1"/>
    </Unit>
    <Unit name="kg/m3">
      <BaseUnit kg="1" m="-3"/>
    </Unit>
    <Unit name="Pa">
      <BaseUnit kg="1" m="-1" s="-2"/>
    </Unit>
    <Unit name="Pa.s">
      <BaseUnit kg="1" m="-1" s="-1"/>
    </Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logEvents" description="initialization, scene and step information"/>
    <Category name="logStatusWarning" description="calls that returned fmi2Warning"/>
    <Category name="logStatusDiscard" description="steps that returned fmi2Discard"/>
    <Category name="logStatusError" description="calls that returned fmi2Error"/>
    <Category name="logStatusFatal" description="calls that returned fmi2Fatal"/>
  </LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="0.01" stepSize="0.0001"/>
  <ModelVariables>
    <ScalarVariable name="shaft.x" valueReference="0" description="shaft displacement from rest, x" causality="input" variability="continuous">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="shaft.y" valueReference="1" description="shaft displacement from rest, y" causality="input" variability="continuous">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="force.x" valueReference="2" description="force of the bush (rubber and fluid) on the shaft, x, without the shaft&apos;s inertia" causality="output" variability="continuous" initial="calculated">
      <Real unit="N"/>
    </ScalarVariable>
    <ScalarVariable name="force.y" valueReference="3" description="force of the bush on the shaft, y" causality="output" variability="continuous" initial="calculated">
      <Real unit="N"/>
    </ScalarVariable>
    <ScalarVariable name="solver.time_step" valueReference="4" description="last time step of the Eulerian core" causality="output" variability="continuous" initial="calculated">
      <Real unit="s"/>
    </ScalarVariable>
    <ScalarVariable name="solver.div_max" valueReference="5" description="max |div v| after the last projection" causality="output" variability="continuous" initial="calculated">
      <Real unit="1/s"/>
    </ScalarVariable>
    <ScalarVariable name="axial_length" valueReference="6" description="axial length of the bush (forces of the cross-section are per metre times this)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="1.0"/>
    </ScalarVariable>
    <ScalarVariable name="materials.rubber.density" valueReference="7" description="rubber density" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg/m3" start="1000.0"/>
    </ScalarVariable>
    <ScalarVariable name="materials.rubber.shear_modulus" valueReference="8" description="rubber shear modulus G" causality="parameter" variability="fixed" initial="exact">
      <Real unit="Pa" start="100000000.0"/>
    </ScalarVariable>
    <ScalarVariable name="materials.rubber.viscosity" valueReference="9" description="rubber Kelvin-Voigt viscosity" causality="parameter" variability="fixed" initial="exact">
      <Real unit="Pa.s" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="materials.fluid.density" valueReference="10" description="fluid density" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg/m3" start="1000.0"/>
    </ScalarVariable>
    <ScalarVariable name="materials.fluid.viscosity" valueReference="11" description="fluid viscosity" causality="parameter" variability="fixed" initial="exact">
      <Real unit="Pa.s" start="100.0"/>
    </ScalarVariable>
    <ScalarVariable name="materials.shaft.density" valueReference="12" description="shaft density" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg/m3" start="5000.0"/>
    </ScalarVariable>
    <ScalarVariable name="grid.cells" valueReference="0" description="cells along the longest side of the mesh" causality="parameter" variability="fixed" initial="exact">
      <Integer start="64"/>
    </ScalarVariable>
    <ScalarVariable name="solver.threads" valueReference="2" description="threads of this instance&apos;s own pool (results do not depend on it)" causality="parameter" variability="fixed" initial="exact">
      <Integer start="1"/>
    </ScalarVariable>
    <ScalarVariable name="solver.substeps" valueReference="1" description="core time steps taken in the last fmi2DoStep" causality="output" variability="discrete" initial="calculated">
      <Integer/>
    </ScalarVariable>
    <ScalarVariable name="scene" valueReference="0" description="scene: a preset name, a TOML file in the FMU&apos;s resources, or an absolute path" causality="parameter" variability="fixed" initial="exact">
      <String start="annulus-elastic"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="3"/>
      <Unknown index="4"/>
      <Unknown index="5"/>
      <Unknown index="6"/>
      <Unknown index="16"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="3"/>
      <Unknown index="4"/>
      <Unknown index="5"/>
      <Unknown index="6"/>
      <Unknown index="16"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
