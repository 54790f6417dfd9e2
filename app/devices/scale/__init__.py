"""The OHAUS Scout Pro balance: its protocol, the exercise counter, the bridge and a simulator."""
