# tests of the map module
