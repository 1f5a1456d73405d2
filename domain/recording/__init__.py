"""The recording format: one MCAP file per gait (docs/architecture.md, "Recording"); writer, reader, schemas.

FORMAT_VERSION is stored in every recording's metadata (`recording_format`); a file without it is version 1, the
format before the key existed. A reader refuses a newer major version with the fix (upgrade finbench).
"""

FORMAT_VERSION = 1
#: the name of the metadata record every finbench recording carries
METADATA_NAME = "finbench"
