"""
A single-threaded executor that keeps its wait set (bringup's default, ``--executor lean``).

rclpy's :class:`~rclpy.executors.SingleThreadedExecutor` rebuilds its wait set at every
wake: it filters every entity through its callback group, enters every handle, builds a
new ``WaitSet``, then wraps each ready callback in a ``Task`` whose handler triggers the
executor's guard condition twice, which wakes the next wait at once for a second full
rebuild.  A py-spy profile of a lockstep run put 59 % of the graph's spin thread there
(wait-set building 28 %, taking 18 %, the rest 13 %; doc/sim.md).

This executor waits on the same entities and calls the same callbacks, in the same order
(node by node: timers, subscriptions, guard conditions, clients, services), but:

* it builds its entity lists and its ``WaitSet`` once, and again only after its guard
  condition fired (rclpy triggers it when a node is added or removed and when a node
  creates or destroys an entity, so the lists are never stale);
* it holds every handle while it waits and dispatches, as rclpy does, so an entity another
  thread destroys meanwhile is destroyed after the wake; in ``spin`` and ``spin_while``
  (bringup, every ``ros2 run`` node) it holds them from one wake to the next, and lets go
  when the guard condition fires or ``spin`` returns; an entity destroyed since the lists
  were made, even by a callback of the same wake, is never called (rclpy skips it too);
* it calls callbacks directly, since in one thread no two callbacks ever overlap and a
  callback group has nothing to exclude;
* it waits on rclpy's own services of each node (parameters, type description) only when
  its last wait on them ended ``SERVICE_POLL`` ago: they are most of its entities (seven a
  node), every wait has rmw attach and detach each one, and nobody calls them at 100 Hz.
  A wait without them ends by then at the latest, and waits again with them if nothing
  else came, so a ``ros2 param`` call is answered within ``SERVICE_POLL`` however busy
  or idle the graph is.

Coroutine callbacks, waitables' ``execute`` (QoS event handlers, actions) and tasks
(``create_task``, futures' done callbacks) run as tasks, as rclpy runs them.
"""

from __future__ import annotations

import inspect
import time
from typing import Callable, Optional

from asoc_ros.nodes.wait_entities import Entities
from rclpy.exceptions import InvalidHandle
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.subscription import Subscription
from rclpy.utilities import timeout_sec_to_nsec

#: How long (s) a request to one of rclpy's own services may wait for a wake that takes it.
SERVICE_POLL = 0.05


class LeanExecutor(SingleThreadedExecutor):
    """rclpy's single-threaded executor with a kept wait set and direct callbacks."""

    def __init__(self, *, context=None) -> None:
        super().__init__(context=context)
        self._entities: Optional[Entities] = None
        self._keep_held = False  # in spin(): the handles stay held from wake to wake
        self._changed = False  # wake() was called since the last wait began
        self._poll_due = 0.0  # monotonic time from which a wait takes rclpy's own services

    def spin(self) -> None:
        """Spin as rclpy's ``spin`` does, holding the handles from one wake to the next."""
        self.spin_while(lambda: self._context.ok() and not self._is_shutdown)

    def spin_while(self, keep_going: Callable[[], bool],
                   timeout_sec: Optional[float] = None) -> None:
        """
        Call ``spin_once(timeout_sec)`` while ``keep_going()``, holding the handles throughout.

        Entering and leaving some sixty handles (mostly parameter services) cost 60 us of
        each wake in bringup, about five of which a lockstep step takes.  Held, a handle
        another thread destroys is destroyed at the next wake: a destroy wakes the executor
        (its guard condition), which then lets go of every handle and builds new lists.
        """
        self._keep_held = True
        try:
            while keep_going():
                self.spin_once(timeout_sec)
        finally:
            self._keep_held = False
            self._let_go()

    def _let_go(self) -> None:
        entities, self._entities = self._entities, None
        if entities is not None:
            entities.release()

    def _spin_once_impl(self, timeout_sec=None,
                        wait_condition: Callable[[], bool] = lambda: False) -> None:
        if self._is_shutdown or not self._context.ok() or wait_condition():
            self._let_go()
            return
        # Tasks first, then the wait, as rclpy: a task waiting on a future is resumed at the
        # next wake (create_task triggers the guard condition, so a new one runs at once).
        self._run_tasks()
        polled = time.monotonic() >= self._poll_due
        entities = self._prepared(polled)
        if entities is None:
            # An entity destroyed this very instant: rclpy's own way, this once.
            return super()._spin_once_impl(timeout_sec, wait_condition)
        try:
            timeout = getattr(timeout_sec, 'timeout', timeout_sec)  # a TimeoutObject's
            self._changed = False
            if not self._wait(entities, timeout, polled):
                self._let_go()
                return
            if self._is_shutdown:
                self._entities = None
                return
            if not self._context.ok():
                self._entities = None
                raise ExternalShutdownException()  # as rclpy's spin raises it
            ws = entities.wait_set
            guards_ready = set(ws.get_ready_entities('guard_condition'))
            stale = entities.guard.handle.pointer in guards_ready
            if stale:
                # Nodes or entities came or went, a task, a wake: new lists next time.
                self._entities = None
            self._dispatch(entities, ws, guards_ready, stale)
        finally:
            if not self._keep_held or self._entities is not entities:
                entities.release()

    def _prepared(self, polled: bool) -> Optional[Entities]:
        # The entities held and in the wait set: the lists kept, else new ones; None if an
        # entity is gone this very instant.
        for fresh in (False, True):
            if fresh:
                self._entities = Entities(self)
            entities = self._entities
            if entities is not None and (entities.held or entities.hold()):
                try:
                    entities.fill(polled)
                    return entities
                except InvalidHandle:
                    # Held since an earlier wake, a handle whose destruction a callback has
                    # asked for since refuses to be entered (a QoS event handler's).
                    pass
            self._let_go()
        return None

    def _wait(self, entities: Entities, timeout: Optional[float], polled: bool) -> bool:
        """
        Wait up to ``timeout`` (None: for ever) for the wait set as filled; False if refused.

        Filled without rclpy's own services, the wait ends when they are due at the latest;
        if nothing else came by then, it waits the rest of ``timeout`` with them too.
        """
        ws = entities.wait_set
        forever = timeout is None or timeout < 0
        if not polled and entities.polled:
            start = time.monotonic()
            cap = self._poll_due - start
            if not forever and timeout <= cap:
                ws.wait(timeout_sec_to_nsec(timeout))
                return True
            ws.wait(timeout_sec_to_nsec(max(cap, 0.0)))
            now = time.monotonic()
            # A guard condition's trigger is spent by the wait that saw it; data and timers
            # stay ready, so a second wait reports them again.
            if now < self._poll_due or ws.get_ready_entities('guard_condition') \
                    or any(w.is_ready(ws) for w in entities.waitables):
                return True
            try:
                entities.fill(True)
            except InvalidHandle:
                return False  # a handle destroyed meanwhile: new lists at the next wake
            timeout = None if forever else max(timeout - (now - start), 0.0)
        ws.wait(timeout_sec_to_nsec(timeout))
        if entities.polled:
            self._poll_due = time.monotonic() + SERVICE_POLL
        return True

    def _alive(self) -> set:
        # The handle pointers of every entity the executor's nodes have now.
        return {entity.handle.pointer for node in self.get_nodes()
                for entities in (node.timers, node.subscriptions, node.guards, node.clients,
                                 node.services) for entity in entities}

    def _run_tasks(self) -> None:
        # Tasks (create_task, coroutine callbacks) run once per wake, as rclpy runs them.
        with self._tasks_lock:
            if not self._tasks:
                return
            tasks = [task for task, _, _ in self._tasks]
        for task in tasks:
            if not task.executing() and not task.done():
                task()
                if task.exception() is not None:
                    raise task.exception()
        with self._tasks_lock:
            self._tasks = [entry for entry in self._tasks if not entry[0].done()]

    def wake(self) -> None:
        """Wake the wait (rclpy's nodes call this when they create or destroy an entity)."""
        self._changed = True
        super().wake()

    def _dispatch(self, entities: Entities, ws, guards_ready, stale: bool) -> None:
        for waitable in entities.waitables:  # before the rest, as rclpy does
            if waitable.is_ready(ws):
                for future in waitable._futures:  # an action's: done callbacks as tasks
                    future._set_executor(self)
                self._run(waitable.execute(waitable.take_data()))
        alive = None
        for _, kind, entity, pointer in entities.ready(guards_ready):
            if stale or self._changed:
                # Something was destroyed since the lists were made, maybe in this wake's
                # callbacks: held, it still works, but it is not called (rclpy skips it).
                stale, self._changed = False, False
                alive = self._alive()
            if alive is not None and pointer not in alive:
                continue
            if kind == 'subscription':
                taken = entity.handle.take_message(entity.msg_type, entity.raw)
                if taken is not None:
                    if entity._callback_type is Subscription.CallbackType.MessageOnly:
                        self._run(entity.callback(taken[0]))
                    else:
                        self._run(entity.callback(*taken))
            elif kind == 'timer':
                # is_timer_ready: rcl reports a cancelled timer ready (rclpy checks it too).
                if entity.handle.is_timer_ready():
                    entity.handle.call_timer()
                    self._run(entity.callback())
            elif kind == 'guard_condition':
                if entity.callback is not None:
                    self._run(entity.callback())
            elif kind == 'client':
                self._answer(entity)
            else:
                self._serve(entity)

    @staticmethod
    def _answer(client) -> None:
        header, response = client.handle.take_response(client.srv_type.Response)
        if header is None:
            return
        try:
            future = client.get_pending_request(header.request_id.sequence_number)
        except KeyError:
            return  # the request was cancelled
        future.set_result(response)

    def _serve(self, service) -> None:
        request, header = service.handle.service_take_request(service.srv_type.Request)
        if header is None:
            return
        response = service.callback(request, service.srv_type.Response())
        if inspect.iscoroutine(response):
            async def serve():
                service.send_response(await response, header)
            self.create_task(serve)
        else:
            service.send_response(response, header)

    def _run(self, result) -> None:
        # An async callback's coroutine runs as rclpy runs it: as a task.
        if inspect.iscoroutine(result):
            self.create_task(result)
