"""cosim stage."""
