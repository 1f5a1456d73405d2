"""The fin's shared vocabulary (above `protocol`, below `bench` and `analysis`): gait, Eq. 1, tables, materials,
channels and the recording format. Imports run protocol <- domain <- bench <- analysis, never back up."""
