"""A simulated robot for the online explorer's closed-loop tests, built from the simulator's parts alone (the true
map, the LiDAR, the motion model), not from the env: it publishes what a SLAM stack would (the known part of its
map as an OccupancyGrid, cropped to what it has seen so that the map grows and its origin moves) and drives along
each route it is given for one decision period."""

from __future__ import annotations

import numpy as np

from explore_env.graph.reach import true_reach
from explore_env.world.lidar import scan
from explore_env.world.maps import FREE, UNKNOWN, random_start
from explore_env.world.motion import drive


class SimRobot:
    def __init__(self, gm, sensor_range_m: float, decision_hz: float = 2.0, seed: int = 0, world_origin=(0.0, 0.0),
                 crop: bool = False, robot_radius_m: float = 0.25):
        self.truth = np.ascontiguousarray(gm.occupied, bool)
        self.res = gm.res_m
        self.range = sensor_range_m
        self.period = 1.0 / decision_hz
        self.world = np.asarray(world_origin, np.float64)  # where the true map's corner is in the map frame
        self.crop = crop
        self.pos = np.asarray(gm.start_xy if gm.start_xy is not None else
                              random_start(gm, np.random.default_rng(seed)), np.float64)
        r, c = int(self.pos[1] // self.res), int(self.pos[0] // self.res)
        self.reach = true_reach(self.truth, (r, c), self.res, robot_radius_m)
        self.belief = np.zeros(self.truth.shape, np.int8)
        self.speed = self.heading = 0.0
        self.distance_m = 0.0
        self.scans = [self.pos.copy()]
        scan(self.truth, self.belief, self.pos, self.range, self.res)
        self.belief[r, c] = FREE

    def coverage(self) -> float:
        return float(np.count_nonzero((self.belief != UNKNOWN) & self.reach)) / float(self.reach.sum())

    def map_message(self):
        """(int8 grid, resolution, origin (x, y, 0)) of the known map, cropped to its known part when asked."""
        grid = np.where(self.belief == UNKNOWN, -1, np.where(self.belief == FREE, 0, 100)).astype(np.int8)
        r0 = c0 = 0
        if self.crop:
            rows, cols = np.flatnonzero((self.belief != UNKNOWN).any(1)), np.flatnonzero((self.belief != UNKNOWN).any(0))
            r0, r1, c0, c1 = max(rows[0] - 2, 0), rows[-1] + 3, max(cols[0] - 2, 0), cols[-1] + 3
            grid = grid[r0:r1, c0:c1]
        return grid, self.res, (self.world[0] + c0 * self.res, self.world[1] + r0 * self.res, 0.0)

    def pose(self):
        return (*(self.pos + self.world), self.heading)

    def take_scans(self):
        """The map-frame positions scanned from since the last call."""
        out = [p + self.world for p in self.scans]
        self.scans = []
        return out

    def follow(self, route_world) -> None:
        """Drive one decision period along a map-frame route that starts at (about) the robot's position."""
        path = np.asarray(route_world, np.float64) - self.world
        path = np.concatenate([self.pos[None], path[1:]]) if len(path) > 1 else self.pos[None]
        d = drive(path, self.speed, self.heading, 2.0, 2.5, self.period, 0.5)
        for p in d.scans:
            scan(self.truth, self.belief, p, self.range, self.res)
            self.scans.append(np.asarray(p, np.float64))
        self.pos, self.speed, self.heading = np.asarray(d.pos, np.float64), d.speed, d.heading
        self.distance_m += d.distance_m
