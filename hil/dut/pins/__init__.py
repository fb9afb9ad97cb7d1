"""``--stimulus dac``: the bench drives the ADC's pins (docs/hil-wiring.md): its DAC
driver (:mod:`~hil.dut.pins.dac`), the emulated electrical chain around the program
(:mod:`~hil.dut.pins.chain`) and the stimulus calibration (:mod:`~hil.dut.pins.calibrate`).
"""
