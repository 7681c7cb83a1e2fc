"""Working precision of the derivation: numbers are carried in mpmath at WORKING_DPS digits
and emitted to 30 (derive.codegen.module.DIGITS)."""

WORKING_DPS = 40
