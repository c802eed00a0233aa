"""Thin rclpy nodes, one module each, wrapping the pure modules (see docs/architecture.md)."""
