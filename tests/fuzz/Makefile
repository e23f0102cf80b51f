# libFuzzer harnesses (clang, AddressSanitizer + UBSan). Run from the repository root:
#   make -f tests/fuzz/Makefile            builds every harness into build-fuzz/
#   tests/fuzz/run.sh                      builds, replays the regressions, fuzzes
# The project's sources are compiled directly with coverage instrumentation; the HTTP
# harnesses replace libmicrohttpd, the store and argon2 with tests/fuzz/fake_*.c.

CC       := clang
BUILD    ?= build-fuzz
FUZZ_SAN ?= address,undefined
CFLAGS   := -g -O1 -std=c11 -D_DEFAULT_SOURCE -D_GNU_SOURCE -Iinclude -Iserver -Itests/fuzz \
            -pthread -fno-omit-frame-pointer -fsanitize=fuzzer-no-link,$(FUZZ_SAN) \
            -fno-sanitize-recover=all -Wall -Wextra -Wno-unused-parameter -I$(BUILD)/gen \
            -fsanitize-coverage-ignorelist=tests/fuzz/coverage-ignore.txt
LDFLAGS  := -fsanitize=fuzzer,$(FUZZ_SAN) -pthread
LIBS_CORE := -ljansson -lklu -llapacke -lopenblas -lm -lnettle

CORE_SRC := $(wildcard server/core/*.c) $(wildcard server/io/*.c)
HTTP_SRC := $(addprefix server/http/,http_server.c http_routes.c http_request.c http_json.c \
              http_access.c http_log.c http_auth.c http_service.c http_metrics.c \
              http_rate.c http_static.c) \
            server/store/secret.c
KIT_SRC  := $(addprefix tests/fuzz/,fake_mhd.c fake_backend.c stub_handlers.c)

obj = $(patsubst %.c,$(BUILD)/obj/%.o,$(1))

LIBLK   := $(BUILD)/liblk-fuzz.a
HTTPOBJ := $(call obj,$(HTTP_SRC) $(KIT_SRC))

HARNESSES := fuzz_assembly fuzz_http_route fuzz_http_json fuzz_http_request fuzz_bvh

.PHONY: all list clean
all: $(addprefix $(BUILD)/,$(HARNESSES))

list:
	@echo $(HARNESSES)

$(BUILD)/obj/%.o: %.c
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -MMD -MP -c $< -o $@

# Stubs for the handlers not linked for real (see stub_handlers.c).
$(BUILD)/gen/stub_list.inc: server/http/handlers.h $(HTTP_SRC)
	@mkdir -p $(dir $@)
	@grep -ohE '^int http_h_[a-z0-9_]+\(' server/http/handlers.h | sed 's/^int //; s/($$//' | \
	    sort -u >$@.all
	@grep -ohE '^int http_h_[a-z0-9_]+\(' $(HTTP_SRC) | sed 's/^int //; s/($$//' | \
	    sort -u >$@.real
	@comm -23 $@.all $@.real | sed 's/.*/STUB(&)/' >$@
	@rm -f $@.all $@.real
$(BUILD)/obj/tests/fuzz/stub_handlers.o: $(BUILD)/gen/stub_list.inc

$(LIBLK): $(call obj,$(CORE_SRC))
	@rm -f $@
	ar rcs $@ $^

$(BUILD)/fuzz_assembly: $(call obj,tests/fuzz/fuzz_assembly.c) $(LIBLK)
	$(CC) $(LDFLAGS) -o $@ $^ $(LIBS_CORE)

$(BUILD)/fuzz_bvh: $(call obj,tests/fuzz/fuzz_bvh.c) $(LIBLK)
	$(CC) $(LDFLAGS) -o $@ $^ $(LIBS_CORE)

$(BUILD)/fuzz_http_route: $(call obj,tests/fuzz/fuzz_http_route.c) $(HTTPOBJ) $(LIBLK)
	$(CC) $(LDFLAGS) -o $@ $^ $(LIBS_CORE)

$(BUILD)/fuzz_http_request: $(call obj,tests/fuzz/fuzz_http_request.c) $(HTTPOBJ) $(LIBLK)
	$(CC) $(LDFLAGS) -o $@ $^ $(LIBS_CORE)

$(BUILD)/fuzz_http_json: $(call obj,tests/fuzz/fuzz_http_json.c) $(HTTPOBJ) $(LIBLK)
	$(CC) $(LDFLAGS) -o $@ $^ $(LIBS_CORE)

clean:
	rm -rf $(BUILD)

-include $(shell find $(BUILD)/obj -name '*.d' 2>/dev/null)
