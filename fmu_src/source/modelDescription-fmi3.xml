<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="3.0"
  modelName="SignalSource"
  instantiationToken="{5b1f2b3e-8d0c-4c67-9a43-2f6e1d7c9a10}"
  description="A signal source: plays the table resources/signals.csv (time, then one column per output; read at instantiation) on its outputs, sample-and-hold at or before t or, with interpolation = 1, linear between rows. The outputs carry the names of the controller FMU's reference inputs and the plant FMU's disturbance inputs."
  version="0.2.0"
  generationTool="hand-written C (fmu_src/source/), trirotor 0.2.0"
  variableNamingConvention="flat">

  <CoSimulation
    modelIdentifier="SignalSource"
    needsExecutionTool="false"
    canBeInstantiatedOnlyOncePerProcess="false"
    canGetAndSetFMUState="false"
    canSerializeFMUState="false"
    providesDirectionalDerivatives="false"
    providesAdjointDerivatives="false"
    providesPerElementDependencies="false"
    canHandleVariableCommunicationStepSize="true"
    maxOutputDerivativeOrder="0"
    providesIntermediateUpdate="false"
    mightReturnEarlyFromDoStep="false"
    canReturnEarlyAfterIntermediateUpdate="false"
    hasEventMode="false"
    providesEvaluateDiscreteStates="false"/>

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
    <Category name="logStatusWarning" description="Calls that returned fmi3Warning"/>
    <Category name="logStatusDiscard" description="Calls that returned fmi3Discard"/>
    <Category name="logStatusError" description="Calls that returned fmi3Error: a bad table names its file and line"/>
    <Category name="logStatusFatal" description="Calls that returned fmi3Fatal (not used)"/>
    <Category name="logAll" description="All of the above"/>
  </LogCategories>

  <DefaultExperiment startTime="0.0" stepSize="0.003"/>

  <ModelVariables>
    <Float64 name="time" valueReference="16" causality="independent" variability="continuous" description="simulation time" unit="s"/>
    <Float64 name="phi_ref" valueReference="0" description="reference Euler angle phi (the controller FMU's input phi_ref)" causality="output" variability="continuous" initial="calculated" unit="rad"/>
    <Float64 name="theta_ref" valueReference="1" description="reference Euler angle theta (the controller FMU's input theta_ref)" causality="output" variability="continuous" initial="calculated" unit="rad"/>
    <Float64 name="psi_ref" valueReference="2" description="reference Euler angle psi (the controller FMU's input psi_ref)" causality="output" variability="continuous" initial="calculated" unit="rad"/>
    <Float64 name="phi_dot_ref" valueReference="3" description="first time derivative of the reference phi (the controller FMU's input phi_dot_ref)" causality="output" variability="continuous" initial="calculated" unit="rad/s"/>
    <Float64 name="theta_dot_ref" valueReference="4" description="first time derivative of the reference theta (the controller FMU's input theta_dot_ref)" causality="output" variability="continuous" initial="calculated" unit="rad/s"/>
    <Float64 name="psi_dot_ref" valueReference="5" description="first time derivative of the reference psi (the controller FMU's input psi_dot_ref)" causality="output" variability="continuous" initial="calculated" unit="rad/s"/>
    <Float64 name="phi_ddot_ref" valueReference="6" description="second time derivative of the reference phi (the controller FMU's input phi_ddot_ref)" causality="output" variability="continuous" initial="calculated" unit="rad/s2"/>
    <Float64 name="theta_ddot_ref" valueReference="7" description="second time derivative of the reference theta (the controller FMU's input theta_ddot_ref)" causality="output" variability="continuous" initial="calculated" unit="rad/s2"/>
    <Float64 name="psi_ddot_ref" valueReference="8" description="second time derivative of the reference psi (the controller FMU's input psi_ddot_ref)" causality="output" variability="continuous" initial="calculated" unit="rad/s2"/>
    <Float64 name="tau_d_phi" valueReference="9" description="external disturbance torque about the phi axis (the plant FMU's input tau_d_phi)" causality="output" variability="continuous" initial="calculated" unit="N.m"/>
    <Float64 name="tau_d_theta" valueReference="10" description="external disturbance torque about the theta axis (the plant FMU's input tau_d_theta)" causality="output" variability="continuous" initial="calculated" unit="N.m"/>
    <Float64 name="tau_d_psi" valueReference="11" description="external disturbance torque about the psi axis (the plant FMU's input tau_d_psi)" causality="output" variability="continuous" initial="calculated" unit="N.m"/>
    <Float64 name="h_phi" valueReference="12" description="uncertain term h_phi(t) of eq. (8), added to the angular acceleration (the plant FMU's input h_phi)" causality="output" variability="continuous" initial="calculated" unit="rad/s2"/>
    <Float64 name="h_theta" valueReference="13" description="uncertain term h_theta(t) of eq. (8), added to the angular acceleration (the plant FMU's input h_theta)" causality="output" variability="continuous" initial="calculated" unit="rad/s2"/>
    <Float64 name="h_psi" valueReference="14" description="uncertain term h_psi(t) of eq. (8), added to the angular acceleration (the plant FMU's input h_psi)" causality="output" variability="continuous" initial="calculated" unit="rad/s2"/>
    <Int32 name="interpolation" valueReference="15" description="0: the row at or before t (sample-and-hold); 1: linear interpolation between the rows around t" causality="parameter" variability="fixed" start="0" min="0" max="1"/>
  </ModelVariables>

  <ModelStructure>
    <Output valueReference="0"/>
    <Output valueReference="1"/>
    <Output valueReference="2"/>
    <Output valueReference="3"/>
    <Output valueReference="4"/>
    <Output valueReference="5"/>
    <Output valueReference="6"/>
    <Output valueReference="7"/>
    <Output valueReference="8"/>
    <Output valueReference="9"/>
    <Output valueReference="10"/>
    <Output valueReference="11"/>
    <Output valueReference="12"/>
    <Output valueReference="13"/>
    <Output valueReference="14"/>
    <InitialUnknown valueReference="0"/>
    <InitialUnknown valueReference="1"/>
    <InitialUnknown valueReference="2"/>
    <InitialUnknown valueReference="3"/>
    <InitialUnknown valueReference="4"/>
    <InitialUnknown valueReference="5"/>
    <InitialUnknown valueReference="6"/>
    <InitialUnknown valueReference="7"/>
    <InitialUnknown valueReference="8"/>
    <InitialUnknown valueReference="9"/>
    <InitialUnknown valueReference="10"/>
    <InitialUnknown valueReference="11"/>
    <InitialUnknown valueReference="12"/>
    <InitialUnknown valueReference="13"/>
    <InitialUnknown valueReference="14"/>
  </ModelStructure>

</fmiModelDescription>
