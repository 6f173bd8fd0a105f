# owned by the filters module; placeholder until its sources land
