"""Real-robot deployment (Sec. 4.6, issue 6): the ROS 1 node, the hardware-in-the-loop simulated chair
and the trial protocol. :mod:`wcrl.deploy.controller` is the ROS-free core (unit-testable);
:mod:`wcrl.deploy.node` and :mod:`wcrl.deploy.sim_node` import rospy only when run."""
from .controller import ControllerConfig, DeploymentController, MedianFilter, load_deployment

__all__ = ["ControllerConfig", "DeploymentController", "MedianFilter", "load_deployment"]
