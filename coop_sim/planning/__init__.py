"""Planning: the piecewise-jerk QP, the solver seam (Clarabel adapter), the lateral profile, lane occupancy, behaviour selection and the braking fallback."""
