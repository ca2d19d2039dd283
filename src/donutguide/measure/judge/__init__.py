"""The judge: the evidence weighed in one place (`verdict`), with the strips' 2-D
agreement (`agreement`) and each frame's stars found in the other (`stars`)."""
