# tests of the pipeline module
