from sb3_maxent.sacd.policies import CnnPolicy, MlpPolicy, MultiInputPolicy
from sb3_maxent.sacd.sacd import SACD

__all__ = ["SACD", "CnnPolicy", "MlpPolicy", "MultiInputPolicy"]
