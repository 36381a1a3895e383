<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="SignalSource"
  guid="{5b1f2b3e-8d0c-4c67-9a43-2f6e1d7c9a10}"
  description="A signal source: plays the table resources/signals.csv (time, then one column per output; read at instantiation) on its outputs, sample-and-hold at or before t or, with interpolation = 1, linear between rows. The outputs carry the names of the controller FMU's reference inputs and the plant FMU's disturbance inputs."
  version="0.2.0"
  generationTool="hand-written C (fmu_src/source/), trirotor 0.2.0"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">

  <CoSimulation
    modelIdentifier="SignalSource"
    needsExecutionTool="false"
    canHandleVariableCommunicationStepSize="true"
    canInterpolateInputs="false"
    maxOutputDerivativeOrder="0"
    canRunAsynchronuously="false"
    canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="true"
    canGetAndSetFMUstate="false"
    canSerializeFMUstate="false"
    providesDirectionalDerivative="false">
    <SourceFiles>
      <File name="source.c"/>
      <File name="instance.c"/>
      <File name="fmi2_wrapper.c"/>
    </SourceFiles>
  </CoSimulation>

  <UnitDefinitions>
    <Unit name="rad">
      <BaseUnit rad="1"/>
    </Unit>
    <Unit name="rad/s">
      <BaseUnit s="-1" rad="1"/>
    </Unit>
    <Unit name="rad/s2">
      <BaseUnit s="-2" rad="1"/>
    </Unit>
    <Unit name="N.m">
      <BaseUnit kg="1" m="2" s="-2"/>
    </Unit>
    <Unit name="s">
      <BaseUnit s="1"/>
    </Unit>
  </UnitDefinitions>

  <LogCategories>
    <Category name="logEvents" description="Mode changes: instantiation (with the table read), initialization, termination, reset"/>
    <Category name="logStatusWarning" description="Calls that returned fmi2Warning"/>
    <Category name="logStatusDiscard" description="Calls that returned fmi2Discard"/>
    <Category name="logStatusError" description="Calls that returned fmi2Error (always logged): a bad table names its file and line"/>
    <Category name="logStatusFatal" description="Calls that returned fmi2Fatal (not used)"/>
    <Category name="logAll" description="All of the above"/>
  </LogCategories>

  <DefaultExperiment startTime="0.0" stepSize="0.003"/>

  <ModelVariables>
    <!-- 1 -->
    <ScalarVariable name="phi_ref" valueReference="0" description="reference Euler angle phi (the controller FMU's input phi_ref)" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- 2 -->
    <ScalarVariable name="theta_ref" valueReference="1" description="reference Euler angle theta (the controller FMU's input theta_ref)" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- 3 -->
    <ScalarVariable name="psi_ref" valueReference="2" description="reference Euler angle psi (the controller FMU's input psi_ref)" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- 4 -->
    <ScalarVariable name="phi_dot_ref" valueReference="3" description="first time derivative of the reference phi (the controller FMU's input phi_dot_ref)" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- 5 -->
    <ScalarVariable name="theta_dot_ref" valueReference="4" description="first time derivative of the reference theta (the controller FMU's input theta_dot_ref)" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- 6 -->
    <ScalarVariable name="psi_dot_ref" valueReference="5" description="first time derivative of the reference psi (the controller FMU's input psi_dot_ref)" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- 7 -->
    <ScalarVariable name="phi_ddot_ref" valueReference="6" description="second time derivative of the reference phi (the controller FMU's input phi_ddot_ref)" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s2"/>
    </ScalarVariable>
    <!-- 8 -->
    <ScalarVariable name="theta_ddot_ref" valueReference="7" description="second time derivative of the reference theta (the controller FMU's input theta_ddot_ref)" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s2"/>
    </ScalarVariable>
    <!-- 9 -->
    <ScalarVariable name="psi_ddot_ref" valueReference="8" description="second time derivative of the reference psi (the controller FMU's input psi_ddot_ref)" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s2"/>
    </ScalarVariable>
    <!-- 10 -->
    <ScalarVariable name="tau_d_phi" valueReference="9" description="external disturbance torque about the phi axis (the plant FMU's input tau_d_phi)" causality="output" variability="continuous" initial="calculated">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- 11 -->
    <ScalarVariable name="tau_d_theta" valueReference="10" description="external disturbance torque about the theta axis (the plant FMU's input tau_d_theta)" causality="output" variability="continuous" initial="calculated">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- 12 -->
    <ScalarVariable name="tau_d_psi" valueReference="11" description="external disturbance torque about the psi axis (the plant FMU's input tau_d_psi)" causality="output" variability="continuous" initial="calculated">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- 13 -->
    <ScalarVariable name="h_phi" valueReference="12" description="uncertain term h_phi(t) of eq. (8), added to the angular acceleration (the plant FMU's input h_phi)" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s2"/>
    </ScalarVariable>
    <!-- 14 -->
    <ScalarVariable name="h_theta" valueReference="13" description="uncertain term h_theta(t) of eq. (8), added to the angular acceleration (the plant FMU's input h_theta)" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s2"/>
    </ScalarVariable>
    <!-- 15 -->
    <ScalarVariable name="h_psi" valueReference="14" description="uncertain term h_psi(t) of eq. (8), added to the angular acceleration (the plant FMU's input h_psi)" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s2"/>
    </ScalarVariable>
    <!-- 16 -->
    <ScalarVariable name="interpolation" valueReference="15" description="0: the row at or before t (sample-and-hold); 1: linear interpolation between the rows around t" causality="parameter" variability="fixed">
      <Integer start="0" min="0" max="1"/>
    </ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <Unknown index="1"/>
      <Unknown index="2"/>
      <Unknown index="3"/>
      <Unknown index="4"/>
      <Unknown index="5"/>
      <Unknown index="6"/>
      <Unknown index="7"/>
      <Unknown index="8"/>
      <Unknown index="9"/>
      <Unknown index="10"/>
      <Unknown index="11"/>
      <Unknown index="12"/>
      <Unknown index="13"/>
      <Unknown index="14"/>
      <Unknown index="15"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="1"/>
      <Unknown index="2"/>
      <Unknown index="3"/>
      <Unknown index="4"/>
      <Unknown index="5"/>
      <Unknown index="6"/>
      <Unknown index="7"/>
      <Unknown index="8"/>
      <Unknown index="9"/>
      <Unknown index="10"/>
      <Unknown index="11"/>
      <Unknown index="12"/>
      <Unknown index="13"/>
      <Unknown index="14"/>
      <Unknown index="15"/>
    </InitialUnknowns>
  </ModelStructure>

</fmiModelDescription>
