"""The simulated drive's active errors, its error register 1001h and error code 603Fh.

CiA 301 defines the error register's bits (the same as CANopenNode's
``CO_errorRegister_t``): 0 generic (set with any error), 1 current, 2 voltage,
3 temperature, 4 communication, 5 device profile specific, 6 reserved, 7
manufacturer specific. Each EMCY code's class (its high byte) sets its bit:
2xxxh current, 3xxxh voltage, 4xxxh temperature, 81xxh communication and 82xxh
protocol error (communication), 83xxh..8Fxxh CiA 402's monitoring codes (device
profile), FFxxh device specific (manufacturer); the others only the generic bit.
Every EMCY carries 1001h as it is after the change (CiA 301: byte 2 of the EMCY).
"""

from __future__ import annotations

from dataclasses import dataclass, field

GENERIC, CURRENT, VOLTAGE, TEMPERATURE = 0x01, 0x02, 0x04, 0x08
COMMUNICATION, DEVICE_PROFILE, MANUFACTURER = 0x10, 0x20, 0x80
#: EMCY codes the drive itself raises (CiA 301 / CiA 402)
EMCY_RPDO_TIMEOUT = 0x8250        # RPDO timeout (the RPDO deadline, 1400h:05)
EMCY_PDO_LENGTH = 0x8210          # PDO not processed due to length error
EMCY_COMMUNICATION = 0x8100       # communication: the connection abort's fault signal (6007h = 1)
EMCY_DEFAULT = 0x5000             # device hardware: the ``error`` fault's default


def class_bits(code: int) -> int:
    """The error register bits an EMCY code sets (0 for 0000h, error reset)."""
    if code == 0:
        return 0
    bits = GENERIC
    top = code >> 12
    if top == 0x2:
        bits |= CURRENT
    elif top == 0x3:
        bits |= VOLTAGE
    elif top == 0x4:
        bits |= TEMPERATURE
    elif code & 0xFF00 in (0x8100, 0x8200):
        bits |= COMMUNICATION
    elif top == 0x8:
        bits |= DEVICE_PROFILE
    elif code & 0xFF00 == 0xFF00:
        bits |= MANUFACTURER
    return bits


@dataclass(slots=True)
class ActiveErrors:
    """The errors present now (EMCY code → whether it latched the power stage's Fault),
    the error register they make, and 603Fh (the last error's code)."""

    codes: dict[int, bool] = field(default_factory=dict)
    register: int = 0
    last_code: int = 0

    def raise_(self, code: int, *, fault: bool) -> bool:
        """Add ``code``; True if it is new (an EMCY is due)."""
        new = code not in self.codes
        self.codes[code] = self.codes.get(code, False) or fault
        self.last_code = code
        self._update()
        return new

    def clear(self, code: int) -> bool:
        """Remove ``code``; True if it was present (an error-reset EMCY is due)."""
        if self.codes.pop(code, None) is None:
            return False
        self._update()
        return True

    def clear_faults(self) -> bool:
        """Remove the codes that latched the Fault (a fault reset); True if any."""
        gone = [c for c, fault in self.codes.items() if fault]
        for c in gone:
            del self.codes[c]
        if gone:
            self.last_code = 0
            self._update()
        return bool(gone)

    def reset(self) -> None:
        """No error (a reset of the application)."""
        self.codes.clear()
        self.register = self.last_code = 0

    def _update(self) -> None:
        reg = 0
        for c in self.codes:
            reg |= class_bits(c)
        self.register = reg


__all__ = ["COMMUNICATION", "CURRENT", "DEVICE_PROFILE", "EMCY_COMMUNICATION", "EMCY_DEFAULT",
           "EMCY_PDO_LENGTH", "EMCY_RPDO_TIMEOUT", "GENERIC", "MANUFACTURER", "TEMPERATURE",
           "VOLTAGE", "ActiveErrors", "class_bits"]
