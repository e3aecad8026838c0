"""Other libraries' formats: ONNX export, Minari datasets, grading any policy (SB3 zips
included)."""
