"""The CAN motor link: codecs (bytes ⇄ frozen dataclasses), bus, drive protocols."""
