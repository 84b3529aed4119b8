"""The object side of a grasp: meshes, body frames, surface curvature and the
curvature-adjusted friction of Appendix A."""
