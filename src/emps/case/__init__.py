"""A case: the TOML file validated into a frozen ``Case`` (``schema``) and the run's derived constants,
computed once (``params.RunParameters``)."""
