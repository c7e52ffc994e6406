"""A run: set-up and stepping (``simulation``), the time loop with its outputs, checkpoints and
endings (``loop``), checkpoints (``checkpoint``), the memory check (``resources``), signals
(``interrupt``) and what a run returns (``results``)."""
