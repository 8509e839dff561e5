"""packmotion ARM side: planning, formats, register map, host driver.

Never imports amaranth or cocotb.
"""
