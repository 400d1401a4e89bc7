"""The oracle of the log-number tests: what C++17's std::to_chars writes for a double, and a check
of every number in a message against it (tests/fmu/test_fmu_log_numbers.py for the plant,
tests/models/test_model_log_numbers.py for the controller and the mission)."""

from __future__ import annotations

import re
from decimal import Decimal

NUMBER = re.compile(r"(?<![\w.])-?\d+(?:\.\d+)?(?:e[+-]\d+)?(?![\w.])")


def shortest(x: float) -> str:
    """What C++17's std::to_chars(first, last, x) writes, from Python's repr.

    repr gives the fewest significant digits that read back as x; to_chars writes them in fixed
    or scientific notation, whichever is shorter (fixed on a tie), scientific with at least two
    exponent digits, and an integer in fixed notation exactly.
    """
    sign, digits, exponent = Decimal(repr(x)).normalize().as_tuple()
    assert isinstance(exponent, int)
    text = "".join(map(str, digits))
    n = len(text)
    e10 = exponent + n - 1  # the exponent of the first digit
    mantissa = text[0] + ("." + text[1:] if n > 1 else "")
    sci = f"{mantissa}e{'-' if e10 < 0 else '+'}{abs(e10):02d}"
    if e10 >= n - 1:
        fixed = str(abs(int(x)))
    elif e10 >= 0:
        fixed = text[: e10 + 1] + "." + text[e10 + 1:]
    else:
        fixed = "0." + "0" * (-e10 - 1) + text
    return ("-" if sign else "") + (fixed if len(fixed) <= len(sci) else sci)


def non_integer_numbers_checked(name: str, text: str) -> int:
    """Assert that every non-integer number of ``text`` is in the shortest form; return how many.

    Plain integer tokens (counts, value references, indices, doubles that are integers) only have
    to be digits.
    """
    checked = 0
    for token in NUMBER.findall(text):
        if re.fullmatch(r"-?\d+", token):
            continue
        value = float(token)
        assert shortest(value) == token, f"{name}: {token} should read {shortest(value)}"
        checked += 1
    return checked
