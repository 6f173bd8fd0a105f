# owned by the synth module; placeholder until its sources land
