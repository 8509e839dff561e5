"""packmotion FPGA side: Amaranth 0.5 gateware of the motion core.

Imports only shared definitions from ``sw``.
"""
