"""The program's ADC drivers (``adc_driver:`` in the vehicle file): the HIL
injection port and the TI ADS1256 board; plus ``HOST:PORT`` parsing.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import Field, field_validator, model_validator

from firmware_bridge.config.strict import Name, PosFloat, PosInt, Strict


class InjectConfig(Strict):
    """The HIL injection port (``qolo-controller --adc inject``, docs/inject.md)."""

    address: str = "127.0.0.1:47110"   # HOST:PORT of the UDP socket the controller binds
    #: bind an address that is not loopback (the port then takes only datagrams
    #: authenticated with ``key_file``); default False: loopback only
    allow_remote: bool = False
    #: the HMAC-SHA256 key (a file of mode 0600, its bytes the key; a relative path is
    #: from the program's working directory): every datagram must carry its tag
    key_file: Annotated[str, Field(min_length=1, max_length=4096)] | None = None

    @field_validator("address")
    @classmethod
    def _address(cls, text: str) -> str:
        split_host_port(text)
        return text


def split_host_port(text: str, *, ephemeral: bool = False) -> tuple[str, int]:
    """``HOST:PORT`` (``[::1]:PORT`` for IPv6) as (host, port); port 0 (any free
    port) only with ``ephemeral``.

    Raises:
        ValueError: not HOST:PORT with a port in 1..65535.
    """
    host, sep, port = text.rpartition(":")
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
    if not sep or not host or not port.isdigit() or not (
            ephemeral or int(port) > 0) or int(port) > 65535:
        raise ValueError(f"expected HOST:PORT with a port in 1..65535, got {text!r}")
    return host, int(port)


#: ADS1256 DRATE register codes by data rate (datasheet Table 19, f_CLKIN = 7.68 MHz)
ADS1256_DRATE = {30000: 0xF0, 15000: 0xE0, 7500: 0xD0, 3750: 0xC0, 2000: 0xB0, 1000: 0xA1,
                 500: 0x92, 100: 0x82, 60: 0x72, 50: 0x63, 30: 0x53, 25: 0x43, 15: 0x33,
                 10: 0x23, 5: 0x13}
ADS1256_PGA = (1, 2, 4, 8, 16, 32, 64)


class Ads1256Config(Strict):
    """The TI ADS1256 on the Waveshare High-Precision AD/DA board (spidev + gpiod).

    Inputs are single-ended (AINx against AINCOM); ``channels`` maps every vehicle
    channel to its AIN input. Register values follow from ``data_rate_sps``
    (DRATE), ``pga_gain`` (ADCON), ``input_buffer`` and ``auto_calibration`` (STATUS).
    """

    spi_bus: Annotated[int, Field(ge=0)]
    spi_device: Annotated[int, Field(ge=0)]
    spi_max_speed_hz: Annotated[int, Field(gt=0, le=1_920_000)]  # SCLK <= f_CLKIN / 4
    gpio_chip: str = Field(min_length=1)                          # e.g. /dev/gpiochip0
    drdy_line: Annotated[int, Field(ge=0)]
    cs_line: Annotated[int, Field(ge=0)]
    reset_line: Annotated[int, Field(ge=0)] | None = None
    clkin_hz: PosInt = 7_680_000
    vref_mv: PosFloat
    pga_gain: int
    data_rate_sps: int
    input_buffer: bool
    auto_calibration: bool
    drdy_timeout_s: PosFloat
    channels: dict[Name, Annotated[int, Field(ge=0, le=7)]]

    @model_validator(mode="after")
    def _registers(self) -> Ads1256Config:
        if self.pga_gain not in ADS1256_PGA:
            raise ValueError(f"pga_gain: must be one of {list(ADS1256_PGA)}")
        if self.data_rate_sps not in ADS1256_DRATE:
            raise ValueError(f"data_rate_sps: must be one of {sorted(ADS1256_DRATE)}")
        ains = list(self.channels.values())
        if len(set(ains)) != len(ains):
            raise ValueError("channels: an AIN input is used by two channels")
        lines = [x for x in (self.drdy_line, self.cs_line, self.reset_line) if x is not None]
        if len(set(lines)) != len(lines):
            raise ValueError("drdy_line: drdy_line, cs_line and reset_line must differ")
        return self

    @property
    def full_scale_mv(self) -> float:
        """Positive full scale 2·VREF/PGA, mV (datasheet Table 16)."""
        return 2.0 * self.vref_mv / self.pga_gain


class AdcDriversConfig(Strict):
    """The program's ADC sources (``qolo-controller --adc``)."""

    inject: InjectConfig = Field(default_factory=InjectConfig)
    ads1256: Ads1256Config | None = None


__all__ = ["ADS1256_DRATE", "ADS1256_PGA", "AdcDriversConfig", "Ads1256Config", "InjectConfig",
           "split_host_port"]
