"""
What the lean executor waits on: its handles, its wait set, and their order of dispatch.

Built once and kept from wake to wake (``asoc_ros/nodes/lean_executor.py`` says when it
builds new ones).  rclpy's own services of each node (parameters, type description) are
held with the rest but go into the wait set only when asked (``fill(polled=True)``): they
are most of its entities, seven a node, and rmw attaches and detaches each one at every
wait.
"""

from __future__ import annotations

from rclpy.exceptions import InvalidHandle
from rclpy.executors import Executor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.parameter_service import ParameterService
from rclpy.type_description_service import TypeDescriptionService

#: Entity kinds in rclpy's order of dispatch within a node, by their wait-set name.
KINDS = ('timer', 'subscription', 'guard_condition', 'client', 'service')

#: rclpy's own services of every node, by the object whose methods answer them: the six
#: parameter services and the type description.  By owner, not by type: a node's own
#: ``SetParameters`` server (a parameter proxy, say) is waited on at every wake.
POLLED = (ParameterService, TypeDescriptionService)


def is_rclpy_own(service) -> bool:
    """Return whether ``service`` is one rclpy made for its node (see :data:`POLLED`)."""
    return isinstance(getattr(service.callback, '__self__', None), POLLED)


class Entities:
    """What the executor waits on: its handles, its wait set, and the dispatch order."""

    def __init__(self, executor: Executor) -> None:
        self.context = executor._context
        self.guard, self.sigint = executor._guard, executor._sigint_gc
        nodes = executor.get_nodes()
        # kind -> {handle pointer: (rank, entity)}: rank is rclpy's order of dispatch (node
        # by node, KINDS in turn), so a wake dispatches only what is ready, in that order.
        self.ranks = {kind: {} for kind in KINDS}
        self.handles = {kind: [] for kind in KINDS}  # what fill adds, per kind
        self.polled = []  # rclpy's own services, which fill adds only when asked
        rank = 0
        for node in nodes:
            for kind, entities in zip(KINDS, (node.timers, node.subscriptions, node.guards,
                                              node.clients, node.services)):
                for entity in entities:
                    self.ranks[kind][entity.handle.pointer] = (rank, entity)
                    polled = kind == 'service' and is_rclpy_own(entity)
                    (self.polled if polled else self.handles[kind]).append(entity.handle)
                    rank += 1
        self.waitables = [w for n in nodes for w in n.waitables]
        count = {kind: len(handles) for kind, handles in self.handles.items()}
        count['service'] += len(self.polled)
        events = 0
        for w in self.waitables:  # QoS event handlers, action servers and clients
            n = w.get_num_entities()
            count['subscription'] += n.num_subscriptions
            count['guard_condition'] += n.num_guard_conditions
            count['timer'] += n.num_timers
            count['client'] += n.num_clients
            count['service'] += n.num_services
            events += n.num_events
        self.wait_set = _rclpy.WaitSet(
            count['subscription'], count['guard_condition'] + 2, count['timer'],
            count['client'], count['service'], events, self.context.handle)
        ws = self.wait_set
        self._adds = [(ws.add_timer, self.handles['timer']),
                      (ws.add_subscription, self.handles['subscription']),
                      (ws.add_guard_condition, self.handles['guard_condition']),
                      (ws.add_client, self.handles['client']),
                      (ws.add_service, self.handles['service'])]
        self._held = []
        self.held = False

    def hold(self) -> bool:
        """
        Hold every handle (as rclpy holds them around a wait); False if one is gone.

        A handle held cannot be destroyed: another thread's destroy waits for
        :meth:`release`.  False means an entity was destroyed since the lists were made.
        """
        if self.guard is None or self.sigint is None:
            return False  # the executor shut down meanwhile
        try:
            for handle in (self.context.handle, self.guard.handle, self.sigint.handle):
                handle.__enter__()
                self._held.append(handle)
            for handles in (*self.handles.values(), self.polled):
                for handle in handles:
                    handle.__enter__()
                    self._held.append(handle)
            for waitable in self.waitables:
                waitable.__enter__()
                self._held.append(waitable)
        except InvalidHandle:
            self.release()
            return False
        self.held = True
        return True

    def fill(self, polled: bool = True) -> None:
        """Put every entity into the (cleared) wait set; rclpy's own services if ``polled``."""
        ws = self.wait_set
        ws.clear_entities()
        for add, handles in self._adds:
            for handle in handles:
                add(handle)
        if polled:
            for handle in self.polled:
                ws.add_service(handle)
        ws.add_guard_condition(self.guard.handle)
        ws.add_guard_condition(self.sigint.handle)
        for waitable in self.waitables:
            waitable.add_to_wait_set(ws)

    def ready(self, guards_ready) -> list:
        """Return (rank, kind, entity, pointer) of every entity ready after a wait, in order."""
        found = []
        for kind in KINDS:
            ranks = self.ranks[kind]
            pointers = guards_ready if kind == 'guard_condition' \
                else self.wait_set.get_ready_entities(kind)
            for pointer in pointers:
                hit = ranks.get(pointer)
                if hit is not None:
                    found.append((hit[0], kind, hit[1], pointer))
        found.sort(key=lambda item: item[0])
        return found

    def release(self) -> None:
        """Let go of every handle held (an entity destroyed meanwhile is destroyed now)."""
        while self._held:
            self._held.pop().__exit__(None, None, None)
        self.held = False
