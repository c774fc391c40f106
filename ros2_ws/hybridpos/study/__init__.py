"""Studies on the batch engine: the paper's figures (`study paper`) and their shared case runner."""
