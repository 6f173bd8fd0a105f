# owned by the recon module; placeholder until its sources land
