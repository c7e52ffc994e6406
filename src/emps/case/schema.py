"""The case schema's public names, for the code that imports them from here: the sections are
``emps.case.sections``, their checks ``emps.case.checks``, loading and ``--set`` handling
``emps.case.loading``."""

from emps.case.loading import (
                               builtin_cases,
                               case_file,
                               load_case,
                               load_resolved,
                               parse_value,
                               read_case_dict,
                               resolved,
                               upgrade_resolved,
)
from emps.case.sections import Case, MotionCfg
from emps.errors import CaseError

__all__ = ["Case", "CaseError", "MotionCfg", "builtin_cases", "case_file", "load_case", "load_resolved",
           "parse_value", "read_case_dict", "resolved", "upgrade_resolved"]
