"""cocotb test modules that run host sessions against the RTL (launched by ``sim.cosim.launch``)."""
