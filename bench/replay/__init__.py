"""Replay: recordings answering as the device that made them did (script from recordings, mock, pty server)."""
