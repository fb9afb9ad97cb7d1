"""The stand-in ``spidev`` and ``gpiod`` packages of ``--stimulus dac``: this directory is
put first on the program's ``PYTHONPATH`` (:data:`hil.dut.pins.chain.SHIM_DIR`), so the
program's ``import spidev`` / ``import gpiod`` find the modules here, which serve the
emulated ADS1256 (:mod:`hil.sim.pins.device`)."""
