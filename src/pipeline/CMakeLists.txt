# owned by the pipeline module; placeholder until its sources land
