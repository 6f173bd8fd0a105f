# tests of the synth module
