"""A case: the TOML file (``loading``) validated into a frozen ``Case`` (``sections``, ``checks``)
and the run's derived constants, computed once (``params.RunParameters``)."""
