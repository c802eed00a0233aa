"""Thin rclpy nodes, one module each, wrapping the pure modules (see DESIGN.md)."""
