"""Figures of the recorded gait, the thesis' ch. 4.1 analogues (matplotlib, Agg backend; no rclpy)."""
