"""The bench's electrical stimulus at the ADC's pins (``--stimulus dac``), as models
written from the chips' datasheets: the 8-channel 16-bit SPI DAC (:mod:`~hil.sim.pins.dac8568`),
the analog path from the DAC's outputs to the ADC's inputs (:mod:`~hil.sim.pins.analog`),
the TI ADS1256 that the vehicle program's own driver talks to (:mod:`~hil.sim.pins.ads1256`),
the shared memory between the bench and the program's process
(:mod:`~hil.sim.pins.shared`), and the ``spidev``/``gpiod`` stand-in packages the bench
puts on the program's ``PYTHONPATH`` (``hil/sim/pins/shim``, docs/hil-wiring.md).
"""
