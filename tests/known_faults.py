"""Scenarios whose plans do not yet meet the physical-validity standard, with why: the tests run
them as strict expected failures (or expect their verification to fail), so a fix shows up as a
test to update and these lists can only shrink."""

KNOWN_COLLIDING: dict[str, str] = {}
"""Plans found with the expected strategy whose verification (dense mesh walk or path NLP) fails."""

KNOWN_UNSOLVED: dict[str, str] = {}
"""Scenarios whose expected plan is not found under the full collision model."""
