# owned by the map module; placeholder until its sources land
