"""The recording format: one MCAP file per gait (docs/architecture.md, "Recording"); writer, reader, schemas.

FORMAT_VERSION is stored in every recording's metadata (`recording_format`); a file without it is version 1, the
format before the key existed. A reader refuses a newer major version with the fix (upgrade finbench).

Version 2: log_time is device time on the session's wall-clock timeline (domain.recording.timeline; the `timeline`
metadata key), every message carries the host's receive time as its publish_time, and /fin/calibrated holds samples
in units. Version 1 (log_time the host's read time, publish_time device time from boot) is still read.
"""

FORMAT_VERSION = 2
#: the name of the metadata record every finbench recording carries
METADATA_NAME = "finbench"
