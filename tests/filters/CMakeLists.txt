# tests of the filters module
