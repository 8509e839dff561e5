"""Bit-exact pure-Python model of the motion core."""
