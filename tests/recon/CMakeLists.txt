# tests of the recon module
