import pytest


@pytest.fixture
def ros():
    """A private rclpy context and executor for one test (see ros_support.RosSession)."""
    from ros_support import RosSession
    session = RosSession()
    yield session
    session.close()
