from stable_baselines3.sac.policies import CnnPolicy, MlpPolicy, MultiInputPolicy

from sb3_maxent.maxent_sac.maxent_sac import MaxEntSAC

__all__ = ["CnnPolicy", "MaxEntSAC", "MlpPolicy", "MultiInputPolicy"]
