"""packmotion ARM side: planning, formats, register map and host driver. Never imports amaranth or cocotb."""
