"""Exception hierarchy of the planner: every error the library raises derives from LgpError."""


class LgpError(Exception):
    """Root of all planner errors."""


class ProblemError(LgpError, ValueError):
    """A problem description is malformed: the message names the field and its valid range."""


class ConfigError(LgpError, ValueError):
    """A PlannerConfig field is out of range: the message names the field and its valid range."""


class ModelError(LgpError):
    """A robot or kinematic model cannot be built (unsupported joint type, missing frame)."""


class SolverError(LgpError):
    """A numerical solver failed in a way that cannot be recorded as an infeasible outcome."""
