"""The time stepper: the passes of one step (``passes``), whole steps in compiled code (``driver``),
the buffers and lists around it (``engine``), the constants it reads (``params``) and the first
compile on two cores (``warmup``)."""
