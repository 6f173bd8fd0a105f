# tests of the measure module
