"""From the vehicle to the bench: a flight recording replayed through the current
controller (``hil replay-log``), turned into a regression scenario (``hil
scenario-from-log``), and ``qolo-controller calibrate`` run end to end against the
bench's prompted rider."""
