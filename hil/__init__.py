"""qolo-hil bench: scenarios, replay ADC, drive simulator, checks, reports, traces, CLI."""

__version__ = "0.1.0"
