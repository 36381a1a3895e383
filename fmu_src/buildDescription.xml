<?xml version="1.0" encoding="UTF-8"?>
<fmiBuildDescription fmiVersion="3.0">

  <!-- One C99 source set for every platform. The headers (model.h, config.h, cosim.h, instance.h,
       trig.h and the FMI 3.0 headers) are next to the sources. libm is declared; a binary built
       without it still loads (sin/cos are referenced weakly, trig.c). -->
  <BuildConfiguration modelIdentifier="TriRotorAttitude" description="TriRotorAttitude, FMI 3.0 Model Exchange and Co-Simulation">
    <SourceFileSet language="C99">
      <SourceFile name="model.c"/>
      <SourceFile name="trig.c"/>
      <SourceFile name="cosim.c"/>
      <SourceFile name="plant.c"/>
      <SourceFile name="instance.c"/>
      <SourceFile name="fmi3_wrapper.c"/>
    </SourceFileSet>
    <Library name="m" external="true" description="the C math library (sin, cos): link with -lm where it is separate from the C library"/>
  </BuildConfiguration>

</fmiBuildDescription>
