# Linkage Studio build. `make run` starts the daemon, `make test` runs the whole suite,
# `make bench` prints the benchmarks. Debian packages come from docker/packages.txt.

CC      ?= gcc
CFLAGS  ?= -g -O2
CFLAGS  += -std=c11 -D_DEFAULT_SOURCE -D_GNU_SOURCE -Iinclude -Iserver -pthread
WARN    := -Wall -Wextra -Wpedantic -Wstrict-prototypes -Wmissing-prototypes \
           -Wold-style-definition -Wpointer-arith -Wvla -Wwrite-strings \
           -Wformat-security -fno-common -Wno-format-truncation
ifdef DEVELOPER
WARN    += -Werror
endif
LDLIBS_CORE := -lklu -llapacke -lopenblas -lm
LDLIBS_IO   := -ljansson
LDLIBS_D    := -lmicrohttpd -lsqlite3 -luv -largon2 -lnettle
LDLIBS_CLI  := -lcurl
LDFLAGS ?=
LDFLAGS += -pthread

# make SANITIZE=1 (address,undefined) | make SANITIZE=thread | SANITIZE=address,...
ifdef SANITIZE
ifeq ($(SANITIZE),1)
override SANITIZE := address,undefined
endif
CFLAGS  += -fsanitize=$(SANITIZE) -fno-sanitize-recover=all -fno-omit-frame-pointer
LDFLAGS += -fsanitize=$(SANITIZE)
BUILD   ?= build-san
endif
BUILD   ?= build

CORE_SRC   := $(wildcard server/core/*.c)
IO_SRC     := $(wildcard server/io/*.c)
RUN_SRC    := $(wildcard server/run/*.c)
CLI_SRC    := $(wildcard server/cli/*.c)
DAEMON_SRC := $(wildcard server/main.c server/http/*.c server/store/*.c server/jobs/*.c)
UNIT_SRC   := $(wildcard tests/unit/*.c tests/unit/*/*.c)
BENCH_SRC  := $(wildcard bench/*.c) tests/unit/core/cmaes_functions.c

obj = $(patsubst %.c,$(BUILD)/obj/%.o,$(1))

LIBLK   := $(BUILD)/liblk.a
LIBLKIO := $(BUILD)/liblkio.a
LIBLKRUN := $(BUILD)/liblkrun.a
LINKAGE := $(BUILD)/linkage
DAEMON  := $(BUILD)/linkaged
UNIT    := $(BUILD)/test_unit

PREFIX  ?= /usr/local

.PHONY: all deps deps-test deps-bench run test check check-structure bench clean install \
        test-slurm faults fuzz test-install load soak
all: deps $(LIBLK) $(LIBLKIO) $(LIBLKRUN) $(LINKAGE) $(if $(DAEMON_SRC),$(DAEMON)) $(UNIT)

deps:
	@docker/deps.sh build
deps-test:
	@docker/deps.sh build test
deps-bench:
	@docker/deps.sh build bench

$(BUILD)/obj/%.o: %.c
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(WARN) -MMD -MP -c $< -o $@

$(LIBLK): $(call obj,$(CORE_SRC))
	@rm -f $@
	ar rcs $@ $^
$(LIBLKIO): $(call obj,$(IO_SRC))
	@rm -f $@
	ar rcs $@ $^
$(LIBLKRUN): $(call obj,$(RUN_SRC))
	@rm -f $@
	ar rcs $@ $^

$(LINKAGE): $(call obj,$(CLI_SRC)) $(LIBLKRUN) $(LIBLKIO) $(LIBLK)
	$(CC) $(LDFLAGS) -o $@ $^ $(LDLIBS_CLI) $(LDLIBS_IO) $(LDLIBS_CORE)
$(DAEMON): $(call obj,$(DAEMON_SRC)) $(LIBLKRUN) $(LIBLKIO) $(LIBLK)
	$(CC) $(LDFLAGS) -o $@ $^ $(LDLIBS_D) $(LDLIBS_IO) $(LDLIBS_CORE)
# Test-only daemon whose default SQLite VFS models the page cache and crashes on cue
# (tests/faults/crashvfs.c, run by tests/faults/crash.sh).
$(BUILD)/linkaged-crashvfs: $(call obj,$(DAEMON_SRC) tests/faults/crashvfs.c) $(LIBLKRUN) $(LIBLKIO) $(LIBLK)
	$(CC) $(LDFLAGS) -o $@ $^ $(LDLIBS_D) $(LDLIBS_IO) $(LDLIBS_CORE)
$(UNIT): $(call obj,$(UNIT_SRC)) $(LIBLKRUN) $(LIBLKIO) $(LIBLK)
	$(CC) $(LDFLAGS) -o $@ $^ $(LDLIBS_IO) $(LDLIBS_CORE)

$(BUILD)/bench_core: $(call obj,$(BENCH_SRC)) $(LIBLKRUN) $(LIBLKIO) $(LIBLK)
	$(CC) $(LDFLAGS) -o $@ $^ -lslvs $(LDLIBS_IO) $(LDLIBS_CORE)

run: all
	@mkdir -p var
	$(if $(DAEMON_SRC),$(DAEMON) --db var/linkage.db --web web,$(LINKAGE) check ../shared/characters/satyr-leg.json)

# The whole suite; closes with "total: N passed, N failed, N skipped" (tests/run.sh:
# LK_SUITES selects suites, LK_SKIP skips some deliberately; any other skip fails).
test: deps-test all
	@BUILD=$(BUILD) tests/run.sh

# The structural checks: the core's ban on I/O, threads and exit (tests/check/symbols.py,
# with liblkio.a as the control it must flag) and the layer map, includes, calls and
# cycles (tests/check/layers.py, map in tests/check/layers.txt). Both always run.
check-structure: all
	@rc=0; python3 tests/check/symbols.py $(LIBLK) --control $(LIBLKIO) || rc=1; \
	    python3 tests/check/layers.py --build $(BUILD) || rc=1; exit $$rc

# The structural checks, then the whole suite: both run, and either failing fails check.
check:
	@rc=0; $(MAKE) --no-print-directory check-structure || rc=1; \
	    $(MAKE) --no-print-directory test || rc=1; exit $$rc

# Jobs on a real single-node Slurm (root: installs slurm-wlm and munge, starts them).
test-slurm: all
	@BUILD=$(BUILD) tests/slurm/run.sh

# libFuzzer harnesses under ASan/UBSan (clang): FUZZ_SECONDS per harness (default 60),
# FUZZ_PARALLEL=2 runs two at once; FUZZ_SECONDS=0 replays the saved regressions only.
fuzz:
	@tests/fuzz/run.sh

# make install into a temporary prefix, then the installed daemon answers /healthz.
test-install:
	@tests/install/run.sh

# Fault injection (tests/faults/inject.sh): the daemon's objects under ASan and UBSan in
# build-inject/, linked with tests/faults/inject.c, which counts every allocation of our
# code, jansson and SQLite, and SQLite's file I/O, and fails the N-th on request
# (argon2 at its smallest cost there, so that the sweep does not spend its time hashing).
INJECT_WRAP := -Wl,--wrap=malloc,--wrap=calloc,--wrap=realloc,--wrap=strdup \
               -Wl,--wrap=strndup,--wrap=pthread_create,--wrap=argon2id_hash_encoded
ifeq ($(BUILD),build-inject)
$(BUILD)/linkaged-inject: $(call obj,$(DAEMON_SRC) tests/faults/inject.c) $(LIBLKRUN) $(LIBLKIO) $(LIBLK)
	$(CC) $(LDFLAGS) $(INJECT_WRAP) -o $@ $^ $(LDLIBS_D) $(LDLIBS_IO) $(LDLIBS_CORE)
else
.PHONY: build-inject/linkaged-inject inject-clean
build-inject/linkaged-inject:
	@$(MAKE) --no-print-directory SANITIZE=1 BUILD=build-inject $@
clean: inject-clean
inject-clean:
	rm -rf build-inject
endif

# The kill -9 fault test at the issue's size: 100 kills over 50 jobs of 2000 evaluations,
# so that the kills land while jobs run (make test runs it small).
faults: all
	@BUILD=$(BUILD) python3 tests/faults/kill9.py --kills 100 --jobs 50 --evals 2000

# Load: 64 connections for 5 minutes of reads, candidate searches and commits (p99, errors,
# every commit in the database). Soak: a moderate load for 30 minutes, RSS every 30 s.
load: all
	@BUILD=$(BUILD) bench/load.sh
soak: all
	@BUILD=$(BUILD) bench/soak.sh

bench: deps-bench all $(BUILD)/bench_core
	OPENBLAS_NUM_THREADS=1 $(BUILD)/bench_core
	@echo "== http (wrk)"
	@BUILD=$(BUILD) bench/http_bench.sh

SYSCONFDIR ?= $(if $(filter /usr,$(PREFIX)),/etc,$(PREFIX)/etc)
UNITDIR    ?= $(PREFIX)/lib/systemd/system

# Programs, the front end, migrations, the systemd unit and a sample configuration.
install: $(LIBLK) $(LIBLKIO) $(LIBLKRUN) $(LINKAGE) $(if $(DAEMON_SRC),$(DAEMON))
	install -d $(DESTDIR)$(PREFIX)/bin $(DESTDIR)$(PREFIX)/share/linkage \
	    $(DESTDIR)$(UNITDIR) $(DESTDIR)$(SYSCONFDIR)/linkage
	install -m 755 $(LINKAGE) $(DESTDIR)$(PREFIX)/bin/
	$(if $(DAEMON_SRC),install -m 755 $(DAEMON) $(DESTDIR)$(PREFIX)/bin/)
	rm -rf $(DESTDIR)$(PREFIX)/share/linkage/web $(DESTDIR)$(PREFIX)/share/linkage/migrations
	cp -r migrations $(DESTDIR)$(PREFIX)/share/linkage/migrations
	mkdir -p $(DESTDIR)$(PREFIX)/share/linkage/web
	tar -C web --exclude=./node_modules --exclude=./test --exclude=./package*.json -cf - . | \
	    tar -C $(DESTDIR)$(PREFIX)/share/linkage/web -xf -
	sed 's|@PREFIX@|$(PREFIX)|g; s|@SYSCONFDIR@|$(SYSCONFDIR)|g' docker/linkaged.service \
	    > $(DESTDIR)$(UNITDIR)/linkaged.service
	sed 's|@PREFIX@|$(PREFIX)|g' docker/linkaged.conf > $(DESTDIR)$(SYSCONFDIR)/linkage/linkaged.conf.sample

clean:
	rm -rf build build-san build-fuzz

-include $(shell find $(BUILD)/obj -name '*.d' 2>/dev/null)
