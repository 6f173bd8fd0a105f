# owned by the measure module; placeholder until its sources land
