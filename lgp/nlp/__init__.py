"""The planner's optimisation problems: the keyframe NLP (``keyframes``), path NLPs, collision rows, IK."""
